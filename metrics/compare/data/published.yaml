# Published numbers of the field for `fpc-metrics compare` (AP in percent).
#
# One entry per method (variant) and dataset. Keys (metrics/published.py checks them):
#   method, variant      display name; `--methods` matches `method`
#   dataset              CAMERA25 | REAL275
#   modality             rgb (no depth at test time) | rgbd
#   training_data        what the model was trained on, as the source states (or "not stated")
#   training_sets        the same as compare reads it: CAMERA (CAMERA train only) | CAMERA+REAL
#                        (CAMERA train and REAL train, together or one after the other) | unknown
#                        (the source opened does not state it)
#   iou_variant          reference (the NOCS code's min/max over axis 0) | per-axis (corrected, as
#                        CATRE / SSC-6D) | unknown
#   pose_mode            pose-only (NOCS: pose AP among detections matched at 3D IoU 0.1) |
#                        with-detection | unknown
#   metric_kind          ap (score-ranked VOC AP, NOCS code) | fraction (correct / matched pairs);
#                        rows read from a compilation are "ap" as the compilation presents them
#                        (mAP tables), not checked paper by paper
#   source               paper + table, or repository + file (+ commit) where the numbers were read
#   verified             primary: the authors' own paper / README / project page was opened and
#                        the numbers match; compilation: they match a compilation by others that
#                        was opened, the original was not; unverified: no source opened here
#   verification         what was and was not checked
#   mean, classes        {metric: AP}; metric names as metrics.evaluate.HEADLINES ("10°" is
#                        rotation-only AP, "10cm" translation-only AP)
#   note                 discrepancies and caveats
# Where sources disagree both rows are kept, each with its source. Sources read for this file in
# December 2026 through the stored copies of the public repositories and papers named below.

not_recorded:
  - source: NOCS paper (Wang et al., CVPR 2019), its own CAMERA25 results table
    reason: >-
      the paper's text could not be opened here (no stored copy with its tables was reachable);
      no number is recorded rather than one from memory. The CAMERA25 NOCS row below is the one
      printed in the FastPoseCNN paper.
  - source: LaPose paper (ECCV 2024), its REAL275 table (a lead says it lists DMSR at 16.3 IoU50)
    reason: not opened here; only the YOPO compilation's DMSR row (28.3 IoU50) is recorded.
  - source: HS-Pose paper (CVPR 2023) and AG-Pose paper (CVPR 2024), their own tables
    reason: >-
      the papers were not opened; the rows below are the numbers in the authors' README files,
      which state they come from a retrained example run (HS-Pose) or an extended version
      (AG-Pose) and may differ from the papers.
  - source: SPD, DualPoseNet, MSOS, CenterSnap papers
    reason: >-
      not opened; their rows below are checked against the kerolex/ObjectPoseEstimationNOCS
      compilation (and, for the RGB rows, the YOPO project page compilation) only.

entries:
  # ------------------------------------------------------------------ CAMERA25
  - method: NOCS
    variant: in FastPoseCNN's table
    dataset: CAMERA25
    modality: rgbd
    training_sets: CAMERA
    training_data: CAMERA train (275K) only, as the FastPoseCNN paper states for its comparison
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: >-
      FastPoseCNN paper (Davalos and Aminian, arXiv 2406.11063), Table "Validation on CAMERA25"
      (tab:camera_performance) and Table "Class-Wise performance on CAMERA25"
      (tab:classwise_camera_performance), NOCS columns
    verified: primary
    verification: >-
      all 5 mean and 18 class-wise values checked against the paper's LaTeX source
      (shared/papers/fastposecnn.tex). The paper says it uses "the reported data with the same
      training amount and type" for NOCS but does not name the publication or run they come from,
      so how they were evaluated is not known.
    note: >-
      The class-wise 5°5cm values average to 40.16, not the 38.14 of the mean table (3D50 and
      10°10cm class values do average to their means). Not the NOCS paper's own CAMERA25 row,
      which is not recorded here.
    mean: {3D25: 90.13, 3D50: 87.58, 5°5cm: 38.14, 10°5cm: 61.24, 10°10cm: 62.01}
    classes:
      bottle: {3D50: 89.18, 5°5cm: 78.99, 10°10cm: 91.56}
      bowl: {3D50: 91.36, 5°5cm: 51.18, 10°10cm: 87.77}
      camera: {3D50: 83.59, 5°5cm: 2.01, 10°10cm: 17.47}
      can: {3D50: 85.28, 5°5cm: 78.78, 10°10cm: 97.32}
      laptop: {3D50: 85.56, 5°5cm: 16.52, 10°10cm: 63.67}
      mug: {3D50: 90.53, 5°5cm: 13.50, 10°10cm: 14.28}

  - method: FastPoseCNN
    variant: paper
    dataset: CAMERA25
    modality: rgb
    training_sets: CAMERA
    training_data: CAMERA train (275K), 50 epochs mask branch + 50 epochs all (the paper)
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: fraction
    source: >-
      FastPoseCNN paper (Davalos and Aminian, arXiv 2406.11063), Table "Validation on CAMERA25"
      (tab:camera_performance) and Table "Class-Wise performance on CAMERA25"
      (tab:classwise_camera_performance), OURS columns
    verified: primary
    verification: all 5 mean and 18 class-wise values checked against the paper's LaTeX source.
    note: >-
      Its own evaluation code (edavalosanaya/FastPoseCNN, source_code/FastPoseCNN/lib/metrics.py)
      is not NOCS-compatible: its "degrees" are the quaternion chord min(|q0 - q1|, |q0 + q1|)
      read as radians (about half the true angle) and each metric is a correct / total fraction
      over pairs matched by 2-D mask IoU, without scores or false positives; one stored version
      even counts a pair as correct when its 3D IoU is below the threshold. The paper's text says
      "5°5cm mAP of 66.69%", which is the table's 3D25; the table gives 5°5cm 67.16. The
      class-wise 3D50 values average to 35.49 and the 5°5cm ones to 67.42, not the 32.33 and
      67.16 of the mean table.
    mean: {3D25: 66.69, 3D50: 32.33, 5°5cm: 67.16, 10°5cm: 84.14, 10°10cm: 91.02}
    classes:
      bottle: {3D50: 20.22, 5°5cm: 77.15, 10°10cm: 97.88}
      bowl: {3D50: 35.08, 5°5cm: 79.18, 10°10cm: 99.13}
      camera: {3D50: 39.53, 5°5cm: 51.88, 10°10cm: 76.90}
      can: {3D50: 26.97, 5°5cm: 81.19, 10°10cm: 99.24}
      laptop: {3D50: 54.12, 5°5cm: 71.07, 10°10cm: 93.45}
      mug: {3D50: 37.00, 5°5cm: 44.03, 10°10cm: 79.53}

  - method: AG-Pose
    variant: ResNet
    dataset: CAMERA25
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the README
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: Leeiieeo/AG-Pose README.md (commit 09daeee), "CAMERA25 test set", row resnet_backbone
    verified: primary
    verification: >-
      all 7 values checked against the README (the authors' extended version of the CVPR 2024
      paper; the paper itself not opened).
    note: >-
      IoU variant and pose mode inferred from the code at HEAD (09daeee): test.py evaluates with
      utils/evaluation_utils.py, whose 3D IoU takes min/max over axis 0 (the corrected lines are
      commented out) and whose compute_independent_mAP defaults to iou_pose_thres=0.1; the
      repository also has utils/CATRE_evaluation_utils.py with CATRE's corrected IoU (AG-Pose
      issue 16: the authors say the code has both). The README does not say which produced it.
    mean: {3D25: 94.7, 3D50: 94.1, 3D75: 91.7, 5°2cm: 77.1, 5°5cm: 82.0, 10°2cm: 85.5, 10°5cm: 91.6}

  - method: AG-Pose
    variant: DINOv2
    dataset: CAMERA25
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the README
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: Leeiieeo/AG-Pose README.md (commit 09daeee), "CAMERA25 test set", row dino_backbone
    verified: primary
    verification: all 7 values checked against the README (extended version; paper not opened).
    note: IoU variant and pose mode inferred from the code, as for the AG-Pose (ResNet) CAMERA25 entry.
    mean: {3D25: 94.7, 3D50: 94.2, 3D75: 92.5, 5°2cm: 79.5, 5°5cm: 83.7, 10°2cm: 87.1, 10°5cm: 92.6}

  # ------------------------------------------------------------------ REAL275, RGB-D
  - method: NOCS
    variant: paper, 128 bins
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: >-
      NOCS paper (Wang et al., CVPR 2019), REAL275 results, as quoted in
      kerolex/ObjectPoseEstimationNOCS README.md (commit 4eb3172), row "NOCS (128 bins)"
    verified: compilation
    verification: >-
      5 values checked against the kerolex README (which says its values are taken from the
      papers) and the project's shared/NOCS_CONVENTIONS.md; the NOCS paper itself could not be
      opened here. The README row also lists IoU-75 30.1, the value of the re-evaluated 32-bin
      row; it is left out here.
    mean: {3D25: 84.9, 3D50: 80.5, 5°5cm: 9.5, 10°5cm: 26.7, 10°10cm: 26.7}

  - method: NOCS
    variant: 32 bins, with SPD's added metrics
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: >-
      kerolex/ObjectPoseEstimationNOCS README.md (commit 4eb3172), row "NOCS (32 bins)" (the
      widely quoted row with 3D75, 5°2cm and 10°2cm, as in SPD's paper)
    verified: compilation
    verification: >-
      all 9 values checked against the kerolex README; SPD's paper not opened. NOCS issue 28
      quotes the paper's 32-bin classification results as 10°5cm 25.2 and 10°10cm 25.8, the same
      as here.
    note: >-
      The same README lists another 32-bin row (84.4 / 79.3 / 16.1 / 43.7 / 43.1) marked "wrong
      reporting from CASS"; it is not recorded. Its 5°10cm (9.8) is below its 5°5cm (10.0), which
      AP at a looser threshold cannot be: one of the two is mistyped in the compilation. The
      5°10cm column was added to the README in August 2022 (not in commit 7bcd7d9).
    mean: {3D25: 84.8, 3D50: 78.0, 3D75: 30.1, 5°2cm: 7.2, 5°5cm: 10.0, 5°10cm: 9.8, 10°2cm: 13.8,
           10°5cm: 25.2, 10°10cm: 25.8}

  - method: SPD
    variant: ""
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: reference
    pose_mode: unknown
    metric_kind: ap
    source: kerolex/ObjectPoseEstimationNOCS README.md (commit 4eb3172), row "Deformnet (RGB-D)"
    verified: compilation
    verification: >-
      all 8 values checked against the kerolex README; SPD's ECCV 2020 paper not opened. The IoU
      variant is from SPD's code (mentian/object-deformnet lib/utils.py takes min/max over axis 0,
      as quoted in its issue 17).
    note: >-
      The same README lists a "Deformnet (RGB)" row (IoU50 75.2, IoU75 46.5, 5°2cm 15.7, 5°5cm
      18.8, 10°2cm 33.7, 10°5cm 47.4) whose input is unclear (SPD needs depth); not recorded.
    mean: {3D25: 83.4, 3D50: 77.3, 3D75: 53.2, 5°2cm: 19.3, 5°5cm: 21.4, 5°10cm: 21.4, 10°2cm: 43.2,
           10°5cm: 54.1}

  - method: DualPoseNet
    variant: ""
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: reference
    pose_mode: unknown
    metric_kind: ap
    source: kerolex/ObjectPoseEstimationNOCS README.md (commit 4eb3172), row "DualPose"
    verified: compilation
    verification: >-
      all 6 values checked against the kerolex README; the ICCV 2021 paper not opened. The IoU
      variant is from Gorilla-Lab-SCUT/DualPoseNet utils/evaluation_utils.py (commit b20ecd4):
      min/max over axis 0.
    mean: {3D50: 79.8, 3D75: 62.2, 5°2cm: 29.3, 5°5cm: 35.9, 10°2cm: 50.0, 10°5cm: 66.8}

  - method: MSOS
    variant: RGB-D
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: kerolex/ObjectPoseEstimationNOCS README.md (commit 4eb3172), row "MSOS (RGB-D)"
    verified: compilation
    verification: all 7 values checked against the kerolex README; the RA-L 2021 paper not opened.
    note: The README marks MSOS rows "different reporting of the results of the methods under comparison".
    mean: {3D25: 81.6, 3D50: 68.1, 3D75: 32.9, 5°5cm: 5.3, 5°10cm: 5.5, 10°5cm: 24.7, 10°10cm: 26.5}

  - method: CenterSnap
    variant: RGB-D
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: kerolex/ObjectPoseEstimationNOCS README.md (commit 4eb3172), row "CenterSnap (RGB-D)"
    verified: compilation
    verification: all 6 values checked against the kerolex README; the ICRA 2022 paper not opened.
    mean: {3D25: 83.5, 3D50: 80.2, 5°5cm: 27.2, 5°10cm: 29.2, 10°5cm: 58.8, 10°10cm: 64.4}

  - method: HS-Pose
    variant: README re-run
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the README
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: >-
      Lynne-Zheng-Linfang/HS-Pose README.md (commit 8bfc2ff), section "Example Code": the result
      of the README's own training and test commands
    verified: primary
    verification: >-
      all 10 values checked against the README; the CVPR 2023 paper not opened (the README says
      some training details changed from the paper). IoU variant and pose mode read from the
      repository's evaluation code (evaluation/evaluate.py calls eval_utils_v1.compute_degree_cm_mAP
      with iou_pose_thres=0.1, use_matches_for_pose=True; its 3D IoU takes min/max over axis 0).
    note: >-
      An earlier README version (commit 91b5506) printed the same numbers under the headers
      IoU75 | IoU50 | IoU25, i.e. with 3D25 and 3D75 swapped; the later header (IoU25 first) is
      used here.
    mean: {3D25: 84.3, 3D50: 82.8, 3D75: 75.3, 5°2cm: 46.2, 5°5cm: 56.1, 10°2cm: 68.9, 10°5cm: 84.1,
           10°10cm: 85.2, 5°: 59.1, 2cm: 77.8}

  - method: IST-Net
    variant: ""
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the README
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: CVMI-Lab/IST-Net README.md (commit da4a683), "Experimental results", row IST-Net
    verified: primary
    verification: >-
      all 7 values checked against the README; the ICCV 2023 paper not opened. IoU variant and
      pose mode read from the code at HEAD (de27237): utils/evaluation_utils.py takes min/max over
      axis 0 and calls compute_independent_mAP with iou_pose_thres=0.1, use_matches_for_pose=True.
    note: >-
      IST-Net issue 6 (2023) asked the authors to switch to the corrected 3D IoU and they agreed
      to; the code at HEAD still has the NOCS one. The README does not say which produced its
      table.
    mean: {3D50: 82.5, 3D75: 76.6, 5°2cm: 47.5, 5°5cm: 53.4, 10°2cm: 72.1, 10°5cm: 80.5, 10°10cm: 82.6}

  - method: IST-Net
    variant: freeze WE
    dataset: REAL275
    modality: rgbd
    training_sets: unknown
    training_data: not stated in the README
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: CVMI-Lab/IST-Net README.md (commit da4a683), "Experimental results", row "IST-Net freeze WE"
    verified: primary
    verification: >-
      all 7 values checked against the README; the paper not opened. IoU variant and pose mode as
      for the IST-Net row (the repository's evaluation code).
    mean: {3D50: 83.8, 3D75: 79.2, 5°2cm: 47.5, 5°5cm: 54.6, 10°2cm: 70.3, 10°5cm: 80.2, 10°10cm: 82.3}

  - method: AG-Pose
    variant: ResNet
    dataset: REAL275
    modality: rgbd
    training_sets: CAMERA+REAL
    training_data: CAMERA train + REAL train (config/REAL/camera_real.yaml, per the README)
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: Leeiieeo/AG-Pose README.md (commit 09daeee), "REAL275 test set", row resnet_backbone
    verified: primary
    verification: all 7 values checked against the README (extended version; paper not opened).
    note: IoU variant and pose mode inferred from the code, as for the AG-Pose (ResNet) CAMERA25 entry.
    mean: {3D25: 84.3, 3D50: 83.8, 3D75: 77.6, 5°2cm: 56.2, 5°5cm: 62.3, 10°2cm: 73.4, 10°5cm: 81.2}

  - method: AG-Pose
    variant: DINOv2
    dataset: REAL275
    modality: rgbd
    training_sets: CAMERA+REAL
    training_data: CAMERA train + REAL train (config/REAL/camera_real.yaml, per the README)
    iou_variant: reference
    pose_mode: pose-only
    metric_kind: ap
    source: Leeiieeo/AG-Pose README.md (commit 09daeee), "REAL275 test set", row dino_backbone
    verified: primary
    verification: all 7 values checked against the README (extended version; paper not opened).
    note: IoU variant and pose mode inferred from the code, as for the AG-Pose (ResNet) CAMERA25 entry.
    mean: {3D25: 84.3, 3D50: 84.1, 3D75: 80.1, 5°2cm: 57.0, 5°5cm: 64.6, 10°2cm: 75.1, 10°5cm: 84.7}

  # ------------------------------------------------------------------ REAL275, RGB only
  # The rows from "Synthesis" to "GIVEPose" are the YOPO authors' compilation: mikigom/YOPO-project-page
  # index.md (commit cf4af2f, 2026-02-24), "Comparison on the REAL275 dataset. All methods use only
  # RGB input." Columns IoU50 / IoU75 / 10 cm / 10° / 10°/10 cm; "-" cells are left out.
  - method: Synthesis
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "Synthesis (ECCV '20)"
    verified: compilation
    verification: 3 values checked against the YOPO page; the ECCV 2020 paper not opened.
    mean: {10cm: 34.0, 10°: 14.2, 10°10cm: 4.8}

  - method: MSOS
    variant: RGB
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "MSOS (RA-L '21)"
    verified: compilation
    verification: >-
      5 values checked against the YOPO page; IoU50, IoU75 and 10°10cm also agree with the kerolex
      README row "MSOS (RGB)", which adds IoU-25 62.0. The RA-L 2021 paper not opened.
    mean: {3D50: 23.4, 3D75: 3.0, 10cm: 39.5, 10°: 29.2, 10°10cm: 9.6}

  - method: CenterSnap
    variant: RGB
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "CenterSnap-RGB (ICRA '22)"
    verified: compilation
    verification: 2 values checked against the YOPO page; the CenterSnap paper not opened.
    mean: {3D50: 31.5, 10°10cm: 30.1}

  - method: OLD-Net
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "OLD-Net (ECCV '22)"
    verified: compilation
    verification: 5 values checked against the YOPO page; the ECCV 2022 paper not opened.
    mean: {3D50: 25.4, 3D75: 1.9, 10cm: 38.9, 10°: 37.0, 10°10cm: 9.8}

  - method: FAP-Net
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "FAP-Net (ICRA '24)"
    verified: compilation
    verification: 5 values checked against the YOPO page; the ICRA 2024 paper not opened.
    mean: {3D50: 36.8, 3D75: 5.2, 10cm: 49.7, 10°: 49.6, 10°10cm: 24.5}

  - method: DMSR
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "DMSR (ICRA '24)"
    verified: compilation
    verification: >-
      5 values checked against the YOPO page; the DMSR paper (arXiv 2309.10255) not opened beyond
      its abstract.
    note: A lead reports that LaPose's paper lists DMSR at 16.3 IoU50; not checked (see not_recorded).
    mean: {3D50: 28.3, 3D75: 6.1, 10cm: 37.3, 10°: 59.5, 10°10cm: 23.6}

  - method: LaPose
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "LaPose (ECCV '24)"
    verified: compilation
    verification: 4 values checked against the YOPO page; the ECCV 2024 paper not opened.
    mean: {3D50: 17.5, 3D75: 2.6, 10cm: 44.4, 10°10cm: 30.5}

  - method: MonoDiff9D
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "MonoDiff9D (ICRA '25)"
    verified: compilation
    verification: 5 values checked against the YOPO page; the ICRA 2025 paper not opened.
    mean: {3D50: 31.5, 3D75: 6.3, 10cm: 41.0, 10°: 56.3, 10°10cm: 25.7}

  - method: DA-Pose
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "DA-Pose (RA-L '25)"
    verified: compilation
    verification: 5 values checked against the YOPO page; the RA-L 2025 paper not opened.
    mean: {3D50: 28.1, 3D75: 3.6, 10cm: 45.8, 10°: 27.5, 10°10cm: 13.4}

  - method: GIVEPose
    variant: ""
    dataset: REAL275
    modality: rgb
    training_sets: unknown
    training_data: not stated in the source opened
    iou_variant: unknown
    pose_mode: pose-only
    metric_kind: ap
    source: YOPO project page compilation (mikigom/YOPO-project-page index.md, commit cf4af2f), row "GIVEPose (CVPR '25)"
    verified: compilation
    verification: >-
      3 values checked against the YOPO page; the CVPR 2025 paper not opened. The pose mode is
      from ziqin-h/GIVEPose evaluation/evaluate.py (pose AP with iou_pose_thres=0.1; "10 degree"
      = pose_aps[., 10°, last], "10cm" = pose_aps[., last, 10 cm]).
    mean: {3D50: 20.1, 10cm: 45.9, 10°10cm: 34.2}

  - method: YOPO
    variant: R50
    dataset: REAL275
    modality: rgb
    training_sets: CAMERA+REAL
    training_data: CAMERA train + REAL train (configs/yopo/nocs_yopo_real_camera_r50.py, per pitin-ev/YOPO README)
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page (mikigom/YOPO-project-page index.md, commit cf4af2f), row "YOPO R50 (Ours)"
    verified: primary
    verification: >-
      5 values checked against the page; IoU50, IoU75 and 10°10cm also agree with the pitin-ev/YOPO
      README Model Zoo (commit 0e3d0b2). arXiv 2508.14965 opened for its abstract only.
    note: >-
      An earlier page version (commit 134efab, 2025-07-28) gave 64.2 / 16.7 / 70.0 / 54.1 / 37.4.
    mean: {3D50: 67.1, 3D75: 16.6, 10cm: 75.6, 10°: 54.0, 10°10cm: 40.7}

  - method: YOPO
    variant: Swin-L
    dataset: REAL275
    modality: rgb
    training_sets: CAMERA+REAL
    training_data: CAMERA train + REAL train (configs/yopo/nocs_yopo_real_camera_swinl.py, per pitin-ev/YOPO README)
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page (mikigom/YOPO-project-page index.md, commit cf4af2f), row "YOPO Swin-L (Ours)"
    verified: primary
    verification: 5 values checked against the page; 3 also against the pitin-ev/YOPO README Model Zoo.
    note: An earlier page version (commit 134efab) gave 67.1 / 15.8 / 78.0 / 67.9 / 53.3.
    mean: {3D50: 71.6, 3D75: 16.4, 10cm: 77.8, 10°: 67.6, 10°10cm: 52.8}

  - method: YOPO
    variant: Swin-L*, fine-tuned on REAL
    dataset: REAL275
    modality: rgb
    training_sets: CAMERA+REAL
    training_data: >-
      CAMERA + REAL, then fine-tuned on REAL train
      (configs/yopo/nocs_yopo_real_camera_swinl_finetune_real.py, per pitin-ev/YOPO README)
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: ap
    source: YOPO project page (mikigom/YOPO-project-page index.md, commit cf4af2f), row "YOPO* Swin-L (Ours)"
    verified: primary
    verification: >-
      5 values checked against the page; IoU50 79.6 and 10°10cm 54.1 also match the arXiv
      2508.14965 abstract, and IoU50 / IoU75 / 10°10cm the pitin-ev/YOPO README.
    note: >-
      Page versions of July-August 2025 (commits 274a79c to 1feb90e) gave 79.1 / 18.3 / 84.4 /
      67.4 / 56.1 for this row (the first, commit 134efab, footnoted "*" as "trained with additional
      REAL-AUG data augmentation"); the authors replaced them on 2025-08-20 (commit a571a25).
      Quotes of 79.1 / 56.1 come from the old page.
    mean: {3D50: 79.6, 3D75: 19.6, 10cm: 84.4, 10°: 66.0, 10°10cm: 54.1}

  - method: FastPoseCNN
    variant: paper
    dataset: REAL275
    modality: rgb
    training_sets: CAMERA+REAL
    training_data: CAMERA train (275K), then 50 more epochs on REAL train (the paper)
    iou_variant: unknown
    pose_mode: unknown
    metric_kind: fraction
    source: FastPoseCNN paper (Davalos and Aminian, arXiv 2406.11063), section "REAL275 Testing" (text)
    verified: primary
    verification: both values checked against the paper's LaTeX source.
    note: >-
      Computed by its own evaluation code, not NOCS-compatible (quaternion-chord "degrees", a
      correct / total fraction over matched pairs): see the CAMERA25 entry.
    mean: {3D50: 7.18, 5°5cm: 5.18}
