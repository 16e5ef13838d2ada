from rssm_jax.cli import main

raise SystemExit(main())
