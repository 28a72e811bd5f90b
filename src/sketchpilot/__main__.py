from sketchpilot.cli import main

raise SystemExit(main())
