"""Allow ``python -m stepcast``."""

from stepcast.cli import main

raise SystemExit(main())
