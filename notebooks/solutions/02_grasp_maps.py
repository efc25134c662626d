"""Solutions to the exercises of notebook 02 (grasp maps).

Run it from the repository root:  python notebooks/solutions/02_grasp_maps.py
"""

import numpy as np

from agn_lite import cornell, grasp, maps, synthetic
from agn_lite.lessons import examples, exercises
from agn_lite.maps import WIDTH_SCALE


# Exercise 1: decode the angle from the two encoded channels; np.arctan2 works on numbers and whole maps.
def decode_angle(cos2, sin2):
    return 0.5 * np.arctan2(sin2, cos2)  # arctan2 keeps the quadrant of 2 theta; halving gives [-pi/2, pi/2]


# Exercise 2: the width target; np.clip (not min/max) works on whole maps too.
def width_target(width_px):
    return np.clip(width_px / WIDTH_SCALE, 0.0, 1.0)


# Exercise 3 (discussion): with shrink = 1 the whole rectangle is "good", including pixels
# near the jaws. A grasp centred there would put one jaw on the object: the network learns
# to rate off-centre grasps highly, and the peak of the quality map is less sharp. With the
# centre third only pixels near the middle of the opening are positives.
# With 1/5 the positives shrink again (run this file: it counts them on the notebook's sample,
# as the explorer does). Even fewer pixels then say "grasp here" against the "no grasp" rest,
# so the loss is dominated by the background, and the loss treats a peak a few pixels off the
# strip as background.
def positive_pixels(shrink):
    """(pixels with quality 1, all pixels) in the explorer's first crop of notebook 02's sample."""
    samples = cornell.find_cornell_samples(synthetic.ensure_dataset())
    sample = samples[min(16, len(samples) - 1)]  # the notebook's sample
    rgb, positives = cornell.load_rgb(sample.rgb), grasp.load_cornell_rectangles(sample.positives)
    crop, rectangles, _ = examples.augmented_crop(rgb, positives)  # no rotation, no zoom: the sliders' start
    quality = maps.draw_maps(rectangles, crop.shape, shrink=shrink)[0]
    return int((quality > 0).sum()), quality.size


if __name__ == "__main__":
    exercises.check_angle_decoding(decode_angle)
    exercises.check_width_encoding(width_target)
    for label, shrink in (("1", 1.0), ("1/3", 1 / 3), ("1/5", 0.2)):
        on, total = positive_pixels(shrink)
        print(f"shrink {label}: quality = 1 on {on} of {total} pixels ({100 * on / total:.1f}%)")
