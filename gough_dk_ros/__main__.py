"""``python -m gough_dk_ros``: the ``gough-dk`` command (:func:`gough_dk_ros.cli.main`)."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
