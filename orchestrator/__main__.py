"""``python -m orchestrator`` is the ``handshake`` command."""

from orchestrator.cli import main

raise SystemExit(main())
