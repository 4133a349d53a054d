"""The peer of ``bench.process``: MediaPipe FaceLandmarker run as a whole process over a
video, the way its Tasks API documents it (VIDEO mode, blendshapes and the facial
transformation matrix on), writing one JSON line per frame.  Not faced code: it uses
OpenCV to decode and MediaPipe only.

``python -m bench._mediapipe_process VIDEO MODEL OUT.jsonl``
"""

from __future__ import annotations

import json
import sys


def main(argv: list[str]) -> int:
    import cv2
    import mediapipe as mp
    from mediapipe.tasks.python import BaseOptions, vision

    video, model, out_path = argv
    options = vision.FaceLandmarkerOptions(
        base_options=BaseOptions(model_asset_path=model),
        running_mode=vision.RunningMode.VIDEO, num_faces=1,
        output_face_blendshapes=True, output_facial_transformation_matrixes=True)
    cap = cv2.VideoCapture(video, cv2.CAP_FFMPEG)
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    faces = i = 0
    with vision.FaceLandmarker.create_from_options(options) as lm, open(out_path, "w") as out:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            res = lm.detect_for_video(mp.Image(image_format=mp.ImageFormat.SRGB, data=rgb),
                                      int(i * 1000 / fps))
            face = bool(res.face_landmarks)
            faces += face
            rec = {"i": i, "face": face, "weights": {c.category_name: round(c.score, 5)
                                                     for c in res.face_blendshapes[0]} if face else {}}
            out.write(json.dumps(rec, separators=(",", ":")) + "\n")
            i += 1
    print(f"mediapipe: {i} frames, {faces} with a face", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
