"""What the tank adds to pidgym's registries (``pidgym.systems`` entry point): one problem and
its Gymnasium id. Data only."""

PROBLEMS = (
    {
        "name": "example-tank",
        "target": "pidgym_plugin_example.tank.problem:TankProblem",
        "description": "gravity-drained tank: level setpoint step, IAE, any controller structure",
    },
)

ENVS = {"ExampleTankPID-v0": "example-tank"}
