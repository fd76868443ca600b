"""Post-processing of FastPoseCNN's raw outputs, batched torch, the same code on CPU and CUDA:
class_compression -> break_masks -> vote_centroids -> aggregate -> recover_pose (decode = all)."""

from fastposecnn.postprocess.aggregate import aggregate, average_quaternions
from fastposecnn.postprocess.components import break_masks, connected_components
from fastposecnn.postprocess.compress import class_compression, dense_map
from fastposecnn.postprocess.decode import Detections, decode, image_generator, make_generator
from fastposecnn.postprocess.instances import Instances, instances_from_map, instances_from_pixels
from fastposecnn.postprocess.pose import instance_bboxes, matrix_from_quaternion, recover_pose
from fastposecnn.postprocess.voting import least_squares_centroid, vote_centroids

__all__ = ["aggregate", "average_quaternions", "break_masks", "connected_components",
           "class_compression", "dense_map", "Detections", "decode",
           "image_generator", "make_generator", "Instances", "instances_from_map", "instances_from_pixels",
           "instance_bboxes", "matrix_from_quaternion", "recover_pose", "least_squares_centroid",
           "vote_centroids"]
