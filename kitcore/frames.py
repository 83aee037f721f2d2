"""An env's rgb_array frames written as one looping GIF (the live run's ``--gif``)."""

from __future__ import annotations


def save_gif(frames, path: str, fps: int) -> int:
    """Write rgb_array frames as one looping GIF (Pillow, which matplotlib brings); returns the count."""
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return len(images)
