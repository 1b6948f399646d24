"""Linear models and designs on them: linearization, reduction, LQG, input shapers."""
