import sys

try:
    from .cli import main

    status = main()
except KeyboardInterrupt:  # while importing, before `main` catches it
    from .cli import INTERRUPTED

    print(INTERRUPTED, file=sys.stderr)
    status = 130
sys.exit(status)
