"""``python -m fencesctl``: the same CLI as the ``fencesctl`` command."""

from fencesctl.cli.app import main

if __name__ == "__main__":
    main()
