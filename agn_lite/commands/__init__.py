"""The command line and what only it runs: ``cli`` (``python -m agn_lite ...``), ``bench``,
``reproduce`` with its ``report``, the instructor page (``demo``, ``upload``) and ``doctor``.
Nothing is imported here: ``doctor`` must start where torch or OpenCV cannot be imported.
"""
