# transport: see the folder's README/sources
