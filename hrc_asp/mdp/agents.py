"""The two agents of the team assembly: their names, in PettingZoo's agent order."""

ROBOT, HUMAN = "robot", "human"
AGENTS = (ROBOT, HUMAN)

__all__ = ["AGENTS", "HUMAN", "ROBOT"]
