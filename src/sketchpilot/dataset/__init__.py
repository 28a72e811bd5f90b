"""Datasets: crash-safe collection of annotated images, COCO and YOLO export."""
