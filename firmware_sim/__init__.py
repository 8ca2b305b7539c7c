"""The virtual hardware: peripheral models, plant physics, board firmware, hand assembly."""
