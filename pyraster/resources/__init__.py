"""Resources a draw reads: textures, meshes, procedural scenes and cameras, lights and materials,
and images as bytes. Plain numpy (and trimesh for files); nothing here knows about the pipeline.
"""
