"""The paper's cognitive neural controller: identifier, feedback law, obstacle model, planner."""
