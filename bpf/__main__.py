import sys

from bpf.app.cli import main

sys.exit(main())
