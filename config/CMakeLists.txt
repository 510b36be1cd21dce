# config: see the folder's README/sources
