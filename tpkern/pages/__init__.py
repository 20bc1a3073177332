"""Pages people look at: a self-contained ``report.html`` beside a run's outputs
(:mod:`.report`)."""
