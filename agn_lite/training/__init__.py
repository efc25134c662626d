"""The trainer around :func:`agn_lite.fit.fit`: ``train`` (``TrainConfig``, DDP, resume),
``runs`` (run folders, locks, nothing lost) and ``device`` (the device and CPU threads).
"""
