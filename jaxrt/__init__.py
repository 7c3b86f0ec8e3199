"""jaxrt"""
