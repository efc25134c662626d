"""The numbers the AGN paper reports, for side-by-side tables (notebook 05, ``reproduce``).

These are the paper's claims, copied from its Tables I and II: nothing here is
measured by the kit. Accuracies in %, image-wise split on Cornell, rectangle metric.
"""

JACCARDS = (0.25, 0.30, 0.35, 0.40, 0.45)  # the Jaccard thresholds of Table I's columns

# Table I: accuracy (%) at each Jaccard threshold; None where the paper gives no number.
TABLE_I = {
    "Chu et al.": (96.0, 94.9, 92.1, 84.7, None),
    "Morrison et al. (GG-CNN)": (85.4, 83.1, 77.5, 75.3, 70.8),
    "AGN (paper)": (97.8, 97.8, 94.4, 92.1, 84.3),
}

# Table II: (accuracy %, frames per second) as reported, on the authors' hardware (a GPU for AGN).
TABLE_II = {
    "Jiang et al.": (60.5, 0.02),
    "Lenz et al.": (75.6, 0.07),
    "Redmon et al.": (88.0, 3.31),
    "Guo et al.": (93.2, None),
    "Kumra et al.": (88.9, 16.03),
    "Chu et al.": (96.0, 17.24),
    "Morrison et al. (GG-CNN)": (85.4, 52.63),
    "AGN (paper)": (97.8, 45.46),
}

PARAMETERS = 7100  # "about 7.1k" learnable parameters
