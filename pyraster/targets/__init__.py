"""Render targets: where the output merger writes.

``framebuffer.py`` (attachments, formats, clearing, the anti-aliasing resolve, images) and
``blend.py`` (blend state and the blend code it puts in the tile kernel). Imports: resources only.
"""
