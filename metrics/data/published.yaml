# Published numbers for `fpc-metrics compare` (AP in percent). One entry per method and dataset;
# `mean` is the mean over classes, `classes` the class-wise values where the source gives them.
caveat: >-
  FastPoseCNN's own evaluation code did not follow the NOCS evaluation semantics: its "degrees"
  were a quaternion chord (about half the true angle) and its AP ignored scores and false
  positives. Its numbers are therefore not directly comparable with NOCS-style AP computed here.
entries:
  - method: NOCS
    dataset: CAMERA25
    source: >-
      FastPoseCNN paper, table for CAMERA25 validation after training on the 275K CAMERA training
      images (the NOCS column: NOCS trained the same way)
    own_evaluation_caveat: false
    mean: {3D25: 90.13, 3D50: 87.58, 5°5cm: 38.14, 10°5cm: 61.24, 10°10cm: 62.01}
    classes:
      bottle: {3D50: 89.18, 5°5cm: 78.99, 10°10cm: 91.56}
      bowl: {3D50: 91.36, 5°5cm: 51.18, 10°10cm: 87.77}
      camera: {3D50: 83.59, 5°5cm: 2.01, 10°10cm: 17.47}
      can: {3D50: 85.28, 5°5cm: 78.78, 10°10cm: 97.32}
      laptop: {3D50: 85.56, 5°5cm: 16.52, 10°10cm: 63.67}
      mug: {3D50: 90.53, 5°5cm: 13.50, 10°10cm: 14.28}
  - method: FastPoseCNN
    dataset: CAMERA25
    source: >-
      FastPoseCNN paper, table for CAMERA25 validation after training on the 275K CAMERA training
      images
    own_evaluation_caveat: true
    mean: {3D25: 66.69, 3D50: 32.33, 5°5cm: 67.16, 10°5cm: 84.14, 10°10cm: 91.02}
    classes:
      bottle: {3D50: 20.22, 5°5cm: 77.15, 10°10cm: 97.88}
      bowl: {3D50: 35.08, 5°5cm: 79.18, 10°10cm: 99.13}
      camera: {3D50: 39.53, 5°5cm: 51.88, 10°10cm: 76.90}
      can: {3D50: 26.97, 5°5cm: 81.19, 10°10cm: 99.24}
      laptop: {3D50: 54.12, 5°5cm: 71.07, 10°10cm: 93.45}
      mug: {3D50: 37.00, 5°5cm: 44.03, 10°10cm: 79.53}
  - method: NOCS
    dataset: REAL275
    source: NOCS paper (Wang et al., CVPR 2019), REAL275 test, RGB-D
    own_evaluation_caveat: false
    mean: {3D25: 84.9, 3D50: 80.5, 5°5cm: 9.5, 10°5cm: 26.7, 10°10cm: 26.7}
  - method: FastPoseCNN
    dataset: REAL275
    source: FastPoseCNN paper, REAL275 test
    own_evaluation_caveat: true
    mean: {3D50: 7.18, 5°5cm: 5.18}
