"""Image and video decoding: what turns a frame's file (or a video's frame) into RGB pixels."""
