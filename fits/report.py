"""Tables of results with their units, for the terminal and for CSV files."""

import numpy as np
import pandas as pd

#: Barrel fields in table order, with the column label (unit in brackets, reduced units:
#: lengths in fiber radii r, surface tension gamma = 1).
BARREL_COLUMNS = {
    "volume": "volume V/r^3 [-]",
    "contact_angle": "contact_angle [deg]",
    "n": "apex radius n [r]",
    "thickness": "thickness (n-1) [r]",
    "length": "wetted length [r]",
    "pressure": "pressure [gamma/r]",
    "area_lv": "area_lv [r^2]",
    "area_sl": "area_sl [r^2]",
    "energy": "energy [gamma r^2]",
    "projected_area": "projected_area [r^2]",
    "has_inflection": "has_inflection",
}


def barrel_frame(b):
    """One row per barrel, columns labelled with units.

    Parameters
    ----------
    b : barrel.Barrel
        Scalar or array barrel.

    Returns
    -------
    pandas.DataFrame
    """
    data = {label: np.ravel(getattr(b, field)) for field, label in BARREL_COLUMNS.items()}
    return pd.DataFrame(data)


def format_table(frame):
    """Plain-text table: one row per record, or quantity/value pairs for a single record."""
    with pd.option_context("display.max_columns", None, "display.width", 200):
        if len(frame) == 1:
            row = frame.iloc[0]
            width = max(len(c) for c in frame.columns)
            return "\n".join(f"{c:<{width}}  {_fmt(row[c])}" for c in frame.columns)
        return frame.to_string(index=False, float_format=lambda v: f"{v:.10g}")


def _fmt(value):
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    return f"{value:.12g}"
