"""``python -m pidgym`` is the same as the ``pidgym`` console command."""

from pidgym.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
