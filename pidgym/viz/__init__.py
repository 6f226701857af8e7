"""Figure plumbing shared by every plant's figures (matplotlib, Agg canvas; PNG files).

Each plant's own figures live in its package (``pidgym.systems.<plant>.plots``).
"""
