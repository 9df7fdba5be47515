"""RantzerNav: the single-robot navigation env (pymunk backend), its batched twin (numpy backend) and their parts."""
