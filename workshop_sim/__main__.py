import sys

from workshop_sim.cli import main

sys.exit(main())
