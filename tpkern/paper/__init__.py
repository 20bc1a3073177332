"""The seed paper, reproduced: its clouds and exact references (:mod:`.accuracy`), its tables
recomputed beside its figures (:mod:`.validation`), and the full validation report with
figures (:mod:`.report`). Every number the paper gives lives here."""
