"""``rig dashboard``: the Bokeh server and its per-tab documents."""
