"""tpkern's built-in plugins: grid sources and NC dialects.

Each plugin is one module that registers its classes through tpkern's hooks, exactly as a
third-party plugin does; the registry lists them in ``tpkern.plugin.registry.BUILTIN_PLUGINS``.
"""
