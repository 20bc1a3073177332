"""What the controller executes between the programmed points: its motion models and
pre-compensation (:mod:`.trajectory`), the step that keeps a budget (:mod:`.tolerance`), and
machine profiles with axis dynamics (:mod:`.machine`)."""
