"""The trainer around :func:`agn_lite.fit.fit`: ``train`` (``TrainConfig``, DDP, resume),
``runs`` (run folders, locks, nothing lost), ``device`` (device and CPU threads) and
``workers`` (worker processes that end with their parent).
"""
