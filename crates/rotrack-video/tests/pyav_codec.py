"""The independent codec of the video tests: FFmpeg's libx264 and H.264 decoder through PyAV
(the `av` wheel from PyPI, which bundles its FFmpeg build).

    pyav_codec.py encode <folder of %06d.png> <out.mp4> <fps> <crf>
        libx264, yuv420p, High profile with B-frames (x264's defaults), so that the reader meets
        reordered frames and composition offsets as in a phone's clip.
    pyav_codec.py decode <in.mp4> <out.rgb>
        every frame FFmpeg decodes, in presentation order, as rgb24 concatenated: its YUV 4:2:0
        planes converted here with BT.601 limited-range coefficients and each chroma sample
        repeated over its 2x2 pixels (no chroma interpolation, unlike swscale), so that two
        decoders of the same bitstream can be compared picture for picture; prints
        `<frames> <w> <h>`.
"""
import sys

import av
import numpy as np


def encode(folder, out, fps, crf):
    src = av.open(f"{folder}/%06d.png", format="image2", options={"framerate": str(fps)})
    dst = av.open(out, "w")
    stream = None
    for frame in src.decode(video=0):
        if stream is None:
            stream = dst.add_stream("libx264", rate=int(fps))
            stream.width, stream.height = frame.width, frame.height
            stream.pix_fmt = "yuv420p"
            stream.options = {"crf": str(crf), "profile": "high", "bf": "3"}
        for packet in stream.encode(frame.reformat(format="yuv420p")):
            dst.mux(packet)
    for packet in stream.encode():
        dst.mux(packet)
    dst.close()


def decode(path, out):
    n, w, h = 0, 0, 0
    with av.open(path) as c, open(out, "wb") as f:
        for frame in c.decode(video=0):
            yuv = frame.to_ndarray(format="yuv420p").astype(np.float64)
            h, w = frame.height, frame.width
            y = yuv[:h]
            u = yuv[h:h + h // 4].reshape(h // 2, w // 2)
            v = yuv[h + h // 4:].reshape(h // 2, w // 2)
            u = u.repeat(2, axis=0).repeat(2, axis=1)
            v = v.repeat(2, axis=0).repeat(2, axis=1)
            yy = (y - 16.0) * 255.0 / 219.0
            uu, vv = (u - 128.0) * 255.0 / 224.0, (v - 128.0) * 255.0 / 224.0
            r = yy + 1.402 * vv
            g = yy - 0.344136 * uu - 0.714136 * vv
            b = yy + 1.772 * uu
            rgb = np.clip(np.rint(np.stack([r, g, b], axis=-1)), 0, 255).astype(np.uint8)
            f.write(rgb.tobytes())
            n += 1
    print(n, w, h)


if __name__ == "__main__":
    if sys.argv[1] == "encode":
        encode(sys.argv[2], sys.argv[3], float(sys.argv[4]), int(sys.argv[5]))
    elif sys.argv[1] == "decode":
        decode(sys.argv[2], sys.argv[3])
    else:
        sys.exit(f"unknown command {sys.argv[1]}")
