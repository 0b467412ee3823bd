"""flutter"""
