"""What a plugin implements and how tpkern finds it: the hooks (:mod:`.hookspecs`), the
grid-source contract (:mod:`.sources`), the NC-dialect contract (:mod:`.dialects`) and the
registry that loads the built-ins and the entry points (:mod:`.registry`)."""
