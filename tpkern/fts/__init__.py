"""The fast tool servo's table: the table itself (:mod:`.table`), its files (:mod:`.files`)
and the run that makes both from a cloud (:mod:`.run`)."""
