"""The LD-ALC task as Gymnasium environments."""
