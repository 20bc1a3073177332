"""Built-in NC dialects: Power PMAC motion programs and generic RS-274 G-code."""
