from buildingsketch.engine.cli import main

raise SystemExit(main())
