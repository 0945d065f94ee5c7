# SPDX-License-Identifier: GPL-3.0-or-later
"""View3D > Sidebar > Marey: the IK operators with the scene's settings (props.py)."""
import bpy


class MAREY_PT_ik(bpy.types.Panel):
    bl_idname = "MAREY_PT_ik"
    bl_label = "IK"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Marey"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.marey
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            layout.label(text="Select an armature", icon='INFO')

        col = layout.column(align=True)
        col.prop(settings, "use_scene_range")
        sub = col.column(align=True)
        sub.enabled = not settings.use_scene_range
        sub.prop(settings, "frame_start")
        sub.prop(settings, "frame_end")
        col.prop(settings, "step")

        col = layout.column()
        col.prop(settings, "solver")
        col.prop(settings, "tolerance")
        col.prop(settings, "max_iterations")
        col.prop(settings, "prefer")
        col.prop(settings, "mute_constraints")
        col.prop(settings, "keep_mode")

        row = layout.row(align=True)
        row.operator("marey.solve_ik", icon='CON_KINEMATIC')
        row.prop(settings, "insert_keys", text="", icon='KEY_HLT')
        layout.operator("marey.bake_ik", icon='ACTION')

        box = layout.box()
        box.prop(settings, "csv_path")
        box.operator("marey.compare_ik", icon='SORTTIME')


class MAREY_PT_rebake(bpy.types.Panel):
    """The rotation rebake operator (rebake.py)."""
    bl_idname = "MAREY_PT_rebake"
    bl_label = "Rotations"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Marey"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        self.layout.operator("marey.rebake_rotation", icon='FILE_REFRESH')


classes = (MAREY_PT_ik, MAREY_PT_rebake)
