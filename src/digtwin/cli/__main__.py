"""``python -m digtwin.cli`` (as ``python -m digtwin``): the command line."""

from digtwin_launch import main

raise SystemExit(main())
