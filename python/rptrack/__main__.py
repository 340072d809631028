"""``python -m rptrack``: the same command line as the ``rptrack`` script, for environments where the
script's folder is not on PATH (a venv not activated, ``pip install --user``, a ROS workspace)."""

from rptrack.cli import main

if __name__ == "__main__":
    main()
