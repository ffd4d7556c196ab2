"""Asynchronous Ape-X actors: the actor loop and its messages (protocol), the learner loop (learner), and the
backends that start the actors: local processes (local) or Ray actors (ray_backend)."""
