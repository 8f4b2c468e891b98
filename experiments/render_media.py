"""Writing a push rendering to files: the frame strip (PNG, matplotlib), the animated GIF
(Pillow, one shared palette) and the MP4 (imageio-ffmpeg, where installed). Used by
:mod:`experiments.render_push`."""

from __future__ import annotations

import warnings

import numpy as np

from experiments.render_frames import BLUE, ORANGE, RED, WHITE


def save_strip(path, frames, marks, rel_times, captions, title, fallen=None):
    """Frames side by side; white dashed: look-at point; orange: CoM and its floor point;
    ``captions``: one line per frame under its time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(frames)
    hgt, wid = frames[0].shape[:2]
    fig, axes = plt.subplots(1, n, figsize=(1.9 * n, 1.9 * hgt / wid + 0.9), squeeze=False)
    fallen = np.zeros(n, bool) if fallen is None else fallen
    for ax, img, mk, t, cap, fell in zip(axes[0], frames, marks, rel_times, captions, fallen):
        ax.imshow(img)
        ax.plot(mk[:2, 0], mk[:2, 1], color="white", ls="--", lw=1.0)
        ax.plot(mk[2:, 0], mk[2:, 1], color="tab:orange", lw=1.0)
        ax.plot(mk[2, 0], mk[2, 1], "o", color="tab:orange", ms=5, mec="k", mew=0.5)
        ax.set_xlim(0, wid)
        ax.set_ylim(hgt, 0)
        ax.set_title(f"t = {t:+.2f} s" + (" (fallen, frozen)" if fell else "") + f"\n{cap}", fontsize=9)
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)



def gif_frame_time(fps):
    """The frame time [s] nearest 1/fps that a GIF can hold (whole centiseconds, >= 0.02 s)."""
    return max(2, round(100.0 / fps)) / 100.0


def save_gif(path, images, frame_time, colors=96):
    """Animated GIF of PIL images (``frame_time`` [s] each, a multiple of 0.01 s; looping).

    One palette for all frames: median cut over a sample of them, plus the exact colours of
    the marks (too few pixels to survive the cut otherwise); no dithering (smaller files)."""
    from PIL import Image

    step = max(1, len(images) // 8)
    sample = images[::step]
    atlas = Image.new("RGB", (images[0].width, images[0].height * len(sample)))
    for k, im in enumerate(sample):
        atlas.paste(im, (0, k * images[0].height))
    exact = [BLUE, WHITE, RED, ORANGE, (0, 0, 0)]
    cut = atlas.quantize(colors=colors - len(exact), method=Image.Quantize.MEDIANCUT)
    pal = Image.new("P", (1, 1))
    pal.putpalette(cut.getpalette()[:3 * (colors - len(exact))] + [c for rgb in exact for c in rgb])
    frames = [im.quantize(palette=pal, dither=Image.Dither.NONE) for im in images]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=round(1000 * frame_time), loop=0,
                   optimize=True, disposal=1)


def save_mp4(path, images, fps: float):
    """MP4 via imageio-ffmpeg; returns False (and writes nothing) where it is not installed."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return False
    warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)  # ffmpeg subprocess
    w = imageio_ffmpeg.write_frames(path, images[0].size, fps=fps, macro_block_size=1)
    w.send(None)
    for im in images:
        w.send(np.ascontiguousarray(np.asarray(im)))
    w.close()
    return True
