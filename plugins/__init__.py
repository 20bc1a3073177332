"""tpkern's built-in plugins: grid sources and NC dialects.

Each plugin is one module that registers its classes through tpkern's hooks, exactly as a
third-party plugin does. The hook machinery arrives with the plugin system; until then this
package only reserves its place, and the core holds no controller code.
"""
