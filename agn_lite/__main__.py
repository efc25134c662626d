"""``python -m agn_lite``: see :mod:`agn_lite.commands.cli`."""

import os
import sys

# Before torch is imported: OpenMP threads sleep while they wait instead of spinning. With torch's
# default, one busy process beside a training run slows its steps several times over (training/device.py).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

if sys.argv[1:] == ["doctor"]:
    # The command for broken environments runs before the command line's imports (numpy,
    # OpenCV, torch): it must work, and say what is missing, when those cannot be imported.
    from .commands.doctor import doctor

    sys.exit(0 if doctor() else 1)

try:
    from .commands.cli import main
except ImportError as e:  # a broken environment: one line pointing at the command that explains it
    print(
        f"error: cannot start agn_lite ({e}): run 'python -m agn_lite doctor' to see what is missing", file=sys.stderr
    )
    sys.exit(2)

sys.exit(main())
