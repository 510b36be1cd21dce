# idl: see the folder's README/sources
