"""Review of recorded bags: the ``snake_bag`` command line tool (info, export, plot, report)."""
