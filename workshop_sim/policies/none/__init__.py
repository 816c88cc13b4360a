"""Policy ``none``: the reactive core's defaults, every route planned on geometric lengths."""
