"""A third-party plant package: a gravity-drained tank, added to pidgym as one package plus
one registry entry (``[project.entry-points."pidgym.systems"]``, naming :mod:`.catalogue`)."""
