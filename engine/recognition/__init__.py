"""Recognition: which block type the strokes mean, and freeform outline segmentation.

    from buildingsketch.engine.recognition import recognize, Recognizer, Prediction
    p = recognize(strokes)              # Prediction(label: str | None, confidence, scores)
    r = Recognizer(registry, threads=1)
    r.predict(strokes); r.segment(points); r.model_hashes()

Run time needs onnxruntime, numpy and numba (the feature and outline-fit kernels, compiled on
first use and cached on disk); training (`buildingsketch train`, train.py) needs torch. See
docs/recognition.md.
"""
from buildingsketch.engine.recognition.runtime import Prediction, Recognizer, get_recognizer, recognize

__all__ = ["Prediction", "Recognizer", "get_recognizer", "recognize"]
