"""``python -m agents.experiment``: the command line of agents.experiment.cli."""

from agents.experiment.cli import main

if __name__ == "__main__":
    main()
