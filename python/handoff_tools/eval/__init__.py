"""The paper's evaluation protocol: velocity tracking and the robust bilateral workspace."""
