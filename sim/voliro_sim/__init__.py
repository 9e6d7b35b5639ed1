"""VoliroX model, allocation, controller and simulator (Bodie et al., ISER 2018)."""
