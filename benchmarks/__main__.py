from .mu_bounds import main

raise SystemExit(main())
